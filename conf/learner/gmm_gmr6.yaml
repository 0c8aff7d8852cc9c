# gmm_gmr (conf/learner/gmm_gmr.yaml) with six Gaussians instead of Lin et al.'s four: the trajectory then
# follows the demonstrated place and release closely enough to set the cup down within 1 cm after a
# hold at the top of the carry (the combined and compare experiments' demonstration learner).
defaults:
  - gmm_gmr
  - _self_

n_components: 6
