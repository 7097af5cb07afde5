# Small full-state build for the end-to-end tests (the default vehicle and full-state problem).
vehicle: ../vehicles/hexarotor.yaml
problem: ../problems/full_state.yaml
exploration: ../explorations/full_state_ci.yaml
evaluation: ../evaluation/ci_small.yaml
