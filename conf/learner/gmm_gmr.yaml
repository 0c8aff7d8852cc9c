# GMM/GMR demonstration learner (Lin et al. II-C): a Gaussian mixture over [t, pose (6), force (3)]
# of the demonstrations, and Gaussian mixture regression on time for the desired trajectory.
name: gmm_gmr
n_components: 4        # Gaussians K (Lin et al.: 4 = grasp, lift, place, release), or "bic", or "cv" (by held-out trials)
bic_range: [1, 10]     # inclusive range of K tried when n_components=bic or cv
cv_score: error        # n_components=cv scores a held-out trial by: error (GMR mean) | likelihood (needs more trials)
init: time             # EM init: time (equal time segments) | kmeans | random
align: none            # none | dtw (warp the trials onto a reference trial first)
align_reference: medoid  # medoid | first: the reference trial for align=dtw
reg_covar: 1.0e-4      # covariance floor, as a fraction of each column's variance (unitless)
max_iter: 200          # EM iterations
tol: 1.0e-4            # EM convergence threshold on the mean log-likelihood gain (nats)
n_init: 1              # EM restarts (kmeans / random init)
seed: 0                # seed of the kmeans / random init
finger: mean           # mean (fingertip midpoint, average pinch force) or a finger name (index, thumb)
trial_samples: 300     # samples each trial is resampled to before fitting
n_out: 500             # samples of the generated trajectory (over the mean demonstrated duration, s)
