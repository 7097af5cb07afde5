# Small cascaded build for the end-to-end tests.
vehicle: ../vehicles/hexarotor.yaml
problem: ../problems/outer_loop.yaml
inner_problem: ../problems/inner_loop.yaml
exploration: ../explorations/cascaded_ci.yaml
evaluation: ../evaluation/ci_small.yaml
