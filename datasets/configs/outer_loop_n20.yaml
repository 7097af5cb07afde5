# The default build at N = 20 (the bounded-tick benchmark, docs/RESULTS.md): the same vehicle,
# weights, bounds, exploration and evaluation as default.yaml, twice the prediction horizon.
vehicle: ../vehicles/hexarotor.yaml
problem: ../problems/outer_loop_n20.yaml
exploration: ../explorations/outer_loop.yaml
evaluation: ../evaluation/heldout.yaml
