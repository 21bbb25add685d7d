"""Training loop, sampling backends, evaluation and run folders.

Importing the package registers trained agents as ``agent:RUN_DIR`` policies of ``data/``
(:mod:`clipmotion.experiments.agent_policy`).
"""

import clipmotion.experiments.agent_policy  # noqa: F401  (registers the agent:RUN_DIR policies with data/)
