# Cascaded EPC of the hexarotor: the outer-loop (position) database at 100 Hz over the
# inner-loop (attitude) database at 200 Hz, both in one artifact (docs/cascaded.md).
vehicle: ../vehicles/hexarotor.yaml
problem: ../problems/outer_loop.yaml
inner_problem: ../problems/inner_loop.yaml
exploration: ../explorations/cascaded.yaml
evaluation: ../evaluation/heldout.yaml
