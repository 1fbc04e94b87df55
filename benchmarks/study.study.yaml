# The study the study-tool benchmark (benchmarks/bench_study.py) runs; an example of a study file.
study:
  name: study_bench
  rate: 250.0
  success: {final_tolerance: 1.0e-2, strict_tolerance: 1.0e-3}
  strategies:
    recommended: {params: [../config/recommended.yaml]}
  conditions:
    nominal: {}
    F2 -10%: {param: {F2: 0.9}}
    b1 +10%: {param: {b1: 1.1}}
    torque noise: {torque_noise: 0.01}
  goals:
    random: {count: 30, seed: 7}
