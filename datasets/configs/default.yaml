# Default build: the hexarotor's outer-loop (position) MPC.
vehicle: ../vehicles/hexarotor.yaml
problem: ../problems/outer_loop.yaml
