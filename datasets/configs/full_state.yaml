# Full-state EPC database of the hexarotor: one loop, wrench commands (docs/full_state.md).
vehicle: ../vehicles/hexarotor.yaml
problem: ../problems/full_state.yaml
exploration: ../explorations/full_state.yaml
evaluation: ../evaluation/heldout.yaml
