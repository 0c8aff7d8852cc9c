# Probabilistic movement primitives (Paraschos et al. 2013): a Gaussian over the basis-function weights
# of each demonstration's pose and force.    learner=promp
name: promp
n_basis: 20           # Gaussian basis functions over the phase t / duration, per output
width: 1.0            # basis width (standard deviation) relative to the centre spacing
ridge: 1.0e-6         # ridge penalty of each demonstration's weight fit (per sample)
cov_reg: 1.0e-6       # added to the weight covariance's diagonal (m², rad², N²)
trial_samples: 300    # phase samples each trial is resampled to
n_out: 500            # samples of the generated trajectory (over the mean demonstrated duration, s)
