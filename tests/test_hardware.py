"""clipmotion.hardware: whether bf16 pays on this CPU, and the one warning where it does not."""

from __future__ import annotations

import sys
import warnings

import pytest
import torch

from clipmotion.hardware import cpu_has_bf16_units, warn_if_bf16_is_slow


def units(monkeypatch, amx: bool, avx512_bf16: bool) -> None:
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: amx)
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: avx512_bf16)


@pytest.mark.parametrize(("amx", "avx512_bf16"), [(False, False), (True, False), (False, True), (True, True)])
def test_either_unit_counts(monkeypatch, amx: bool, avx512_bf16: bool) -> None:
    units(monkeypatch, amx, avx512_bf16)
    assert cpu_has_bf16_units() is (amx or avx512_bf16)


def test_warns_on_a_cpu_without_units_with_what_and_the_hint(monkeypatch) -> None:
    units(monkeypatch, False, False)
    with pytest.warns(RuntimeWarning, match=r"^X.precision='bf16' on a CPU without AMX or AVX512-BF16: .*; try fp32$"):
        assert warn_if_bf16_is_slow("X.precision='bf16'", "cpu", hint="try fp32")


@pytest.mark.parametrize(("has_units", "device"), [(True, "cpu"), (False, "cuda"), (True, "cuda")])
def test_silent_with_units_or_off_the_cpu(monkeypatch, has_units: bool, device: str) -> None:
    units(monkeypatch, has_units, False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert not warn_if_bf16_is_slow("X", torch.device(device))


def test_the_warning_points_at_the_caller_of_the_function_that_checks(monkeypatch) -> None:
    units(monkeypatch, False, False)

    def configure() -> None:
        warn_if_bf16_is_slow("X")

    with pytest.warns(RuntimeWarning) as record:
        line = sys._getframe().f_lineno + 1
        configure()  # the user's line
    assert (record[0].filename, record[0].lineno) == (__file__, line)
