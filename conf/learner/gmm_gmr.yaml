# GMM/GMR demonstration learner (Lin et al. II-C). Parameters come with the plugin.
name: gmm_gmr
