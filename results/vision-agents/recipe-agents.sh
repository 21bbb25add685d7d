# The recipe agents of the six paper tasks: the one list that collect.sh collects from and
# rebuild.sh reruns. Source it, set P and F, then call `recipe_agents TASK`; it sets
#   TRAIN  the training set's agents: seeds 0 and 1 of every reward with a run under
#          $P/TASK (drawer-open, plate-slide-side, pick-place, push-back: results/progress-100k/n3/runs),
#          or button-press's and window-close's motion-state seeds 0 and 1 (fp32) and 0
#          (bf16-compiled) under $F (results/fastpath-100k);
#   HELD   the held-out agents the training set never saw: seed 2 of the same rewards (fp32
#          and bf16-compiled for the two $F tasks);
# as space-separated run folders; for any other task it says so on stderr and returns 1.
recipe_agents() {
  TRAIN="" HELD=""
  case $1 in
    button-press-v3|window-close-v3)
      TRAIN="$F/fp32/runs/$1/motion-state/seed0 $F/fp32/runs/$1/motion-state/seed1 $F/bf16-compiled/runs/$1/motion-state/seed0"
      HELD="$F/fp32/runs/$1/motion-state/seed2 $F/bf16-compiled/runs/$1/motion-state/seed2" ;;
    drawer-open-v3|plate-slide-side-v3|pick-place-v3|push-back-v3)
      for r in default motion-progress motion-state; do
        for s in 0 1; do if [ -d "$P/$1/$r/seed$s" ]; then TRAIN="$TRAIN $P/$1/$r/seed$s"; fi; done
        if [ -d "$P/$1/$r/seed2" ]; then HELD="$HELD $P/$1/$r/seed2"; fi
      done ;;
    *) echo "$1 has no recipe agents; one of pick-place-v3, drawer-open-v3, plate-slide-side-v3," \
         "push-back-v3 (results/progress-100k/n3), button-press-v3, window-close-v3 (results/fastpath-100k)" >&2
       return 1 ;;
  esac
}
