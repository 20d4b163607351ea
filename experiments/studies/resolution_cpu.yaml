# The paper's resolution study at CPU scale: half resolution (320x240, the paper's choice) against
# quarter (160x120, every fourth pixel), same field of view. The paper found a clear prediction delay
# and a higher error at quarter resolution, half and full close. Full resolution needs a dataset
# simulated at full resolution and a GPU; it is left out here.
#   spiking-attitude simulate-dataset --config experiments/configs/dataset_paper_cpu.yaml --out data/paper_cpu --workers 2
#   python experiments/run_study.py experiments/studies/resolution_cpu.yaml --out studies/resolution_cpu
name: resolution_cpu
description: Half against quarter resolution, train_vision_cpu.yaml (lr 3e-4, 6000 steps) on dataset_paper_cpu.
base: ../configs/train_vision_cpu.yaml
runs:
  half: {}
  quarter: {model: {options: {resolution: quarter}}}
test:
  arena: ../../data/paper_cpu/test/*.h5
  office: ../../data/paper_cpu/test_office/*.h5
  outdoor: ../../data/paper_cpu/test_outdoor/*.h5
  poster: ../../data/paper_cpu/test_poster/*.h5
threads: 2
