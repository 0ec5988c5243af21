#!/usr/bin/env bash
# One paper-size run in compare_paper/ends_soft_finger/'s world (two cameras, converged noslip,
# soft-finger pads), the layout gather_compare.py reads:
#   bash benchmarks/run_paper_soft_ends.sh ROOT DESIGN METHOD SEED [...]
# DESIGN center, left or right; METHOD proposed or baseline;
# [...] e.g. --presample.suboptimal_skew_share 0.25 (compare_paper/ends_soft_finger_skew025/);
# --train_ssd.with_presamples false for the runs made before session 24 (D1 without d').
# --preset medium (after the others, which it overrides): the same world at the medium size
# (compare_medium/d1_soft_finger_per_picture/).
# A run stopped part-way goes on from its last finished scene when started again on its root.
set -euo pipefail
root=$1 design=$2 method=$3 seed=$4
shift 4
cd "$(dirname "$0")/.."
export MUJOCO_GL=${MUJOCO_GL:-egl} OMP_NUM_THREADS=${OMP_NUM_THREADS:-1} HF_HUB_OFFLINE=1
exec .venv/bin/siamgrasp run --root "$root/cylinder-$design/$method/seed$seed" --preset paper \
  --schedule sequential --method "$method" --seed "$seed" --world.optimum "$design" \
  --world.scene.side_view closing_axis_and_above --world.physics.noslip_iterations 30 \
  --world.physics.noslip_while_closing true --world.gripper.pad_contact soft_finger "$@"
