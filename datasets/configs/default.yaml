# Default build: the hexarotor's outer-loop (position) MPC database.
vehicle: ../vehicles/hexarotor.yaml
problem: ../problems/outer_loop.yaml
exploration: ../explorations/outer_loop.yaml
evaluation: ../evaluation/heldout.yaml
