# underact2r_ros: robust vetting, for an arm that is not exactly its belief (every real arm). Stack it after the
# recommended file:
#   simulate --params-file config/params.yaml --params-file config/recommended.yaml --params-file config/robust.yaml
# Each plan is also run on arms with each parameter 5% off, the drive one period slower and its lag doubled
# (planning/robust.py, docs/planning.md). A plan that holds on all of them is preferred; when none is found the plan
# that succeeds on the belief is kept and a warning names the arm that breaks it (vet_policy: require refuses the
# goal instead). Measured (benchmarks/RESULTS.md 4i, 100 seeded pairs, the controller believing the textbook arm):
# success under an unknown 5 ms lag + one period of delay 85% -> 91%, 10 ms lag 92% -> 97%, link-2 viscous friction
# 20% off 96% -> 98-99%, the ideal arm 99% either way; the cost is a slower move where a fragile one was replaced
# (median 13.3 s -> 14.1 s on the ideal arm) and planning (mean 0.49 s -> 1.22 s per goal on 2 busy cores).
# After identify, its section's vet_uncertainty (the fit's own) replaces the 5% here when stacked after this file.
underact2r_controller:
  ros__parameters:
    vet_uncertainty: 0.05
    vet_policy: prefer
