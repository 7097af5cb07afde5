# Small end-to-end build for the tests (the default vehicle and problem, a short exploration).
vehicle: ../vehicles/hexarotor.yaml
problem: ../problems/outer_loop.yaml
exploration: ../explorations/ci_small.yaml
evaluation: ../evaluation/ci_small.yaml
