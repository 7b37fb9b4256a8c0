kind: mlflow
experiment: torchrl-lb
