# Task-parameterised GMM/GMR demonstration learner (Calinon 2016): a mixture over [t, pose (6), force (3)]
# seen from the "object" and "place" frames of each demonstration (Demonstration.meta["frames"]);
# the trajectory is reproduced at new frames by multiplying the frames' Gaussians, then GMR on time.
name: tp_gmm
n_components: 4        # Gaussians K, or "bic", or "cv" (held-out demonstrations reproduced at their own frames)
bic_range: [1, 10]     # inclusive range of K tried when n_components=bic or cv
frame_pooling: product # product (Calinon: frames' likelihoods multiplied) | geometric (to the power 1/P: agreeing frames not double-counted)
reg_covar: 1.0e-4      # covariance floor, as a fraction of each frame-local column's variance (unitless)
max_iter: 200          # EM iterations
tol: 1.0e-4            # EM convergence threshold on the mean log-likelihood gain (nats)
finger: mean           # mean (fingertip midpoint, average pinch force) or a finger name (index, thumb)
trial_samples: 300     # samples each trial is resampled to before fitting
n_out: 500             # samples of the generated trajectory (over the mean demonstrated duration, s)
