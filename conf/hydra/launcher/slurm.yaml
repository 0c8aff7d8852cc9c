# @package hydra.launcher
# Sweeps on a Slurm cluster through hydra-submitit-launcher (pip install 'forcelfd[slurm]'): every job of a
# multirun becomes a task of one Slurm job array; the sweep folder must be on a file system the nodes share.
#   python -m forcelfd +experiment=compare hydra/launcher=slurm hydra.launcher.partition=cpu
#   python -m forcelfd -m +experiment=cup_water seed=0,1,2,3 hydra/launcher=slurm hydra.launcher.timeout_min=20
# Each job is one single-threaded simulation (PyBullet, numpy): one CPU and a few GB of memory are enough.
defaults:
  - submitit_slurm              # the plugin's own schema (hydra_plugins.hydra_submitit_launcher.config)
  - _self_

submitit_folder: ${hydra.sweep.dir}/.submitit/%j  # submitit's job scripts and logs (%j: the Slurm job id)
timeout_min: 30               # min, wall-clock limit of one job (the default compare job takes well under 1)
cpus_per_task: 1              # CPUs per job
mem_gb: 4                     # GB of memory per job
nodes: 1                      # nodes per job
tasks_per_node: 1             # tasks per node
name: ${hydra.job.name}       # Slurm job name
partition: null               # Slurm partition; set it for your cluster, e.g. hydra.launcher.partition=cpu
account: null                 # Slurm account to charge, if your cluster needs one
qos: null                     # Slurm quality of service
constraint: null              # node features, e.g. "intel"
array_parallelism: 64         # jobs of the array running at once
max_num_timeout: 0            # resubmissions after a timeout (runs do not checkpoint: keep 0)
setup:                        # shell lines run before each job, e.g. activating the environment
  - export OMP_NUM_THREADS=1
additional_parameters: {}     # any other sbatch option, e.g. {mail-type: END, mail-user: me@example.org}
