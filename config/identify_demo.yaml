# A simulated arm that is NOT the controller's belief, to watch `identify` find it (stack after real_arm.yaml):
#   identify --params-file config/real_arm.yaml --params-file config/identify_demo.yaml --out identified.yaml --plot v.png
# The plant section is the "true" arm (the paper's arm, each parameter moved by 10-25%); the controller keeps the
# paper's values as its belief, so the validation shows the belief before far off and the identified model close.
underact2r_plant:
  ros__parameters:
    c1: 0.8        # paper 0.725
    c2: 0.35       # 0.3179
    F1: 0.3        # 0.26
    F2: 0.1        # 0.116
    b1: 0.5        # 0.6236
    b2: 0.1        # 0.1223
