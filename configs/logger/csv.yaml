# TorchRL's CSVLogger: works offline, one CSV per scalar under <run dir>/<experiment>/scalars/.
kind: csv
experiment: logs
