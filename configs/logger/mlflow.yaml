# TorchRL's MLFlowLogger. By default it tracks into a file store in the run directory
# (`MLFLOW_ALLOW_FILE_STORE=true mlflow ui --backend-store-uri <run dir>` shows it); set tracking_uri for a
# server or database. Extra MLFlowLogger arguments (e.g. tags) go under logger.kwargs.mlflow_kwargs.
kind: mlflow
experiment: torchrl-lb
tracking_uri: null
