"""The names of a run's artifacts: plain facts every room (pipeline, viz, benchmarks) imports
from here, without importing the simulator or torch."""

# Dataset names under R/datasets/.
TRIALS = "trials"  # the trial history of Algorithm 1 (collect, score, rescore)
PRESAMPLES = "presamples"  # the pre-samples of the optimum (Algorithm 1, line 1)
EVAL = "eval"  # the test protocol's trials (Section IV-D)
# Checkpoint names under R/checkpoints/.
SN = "sn"  # the Siamese network
SSD = "ssd"  # the grasp detector
