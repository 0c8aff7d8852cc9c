# Nail-imaging force source (Lin et al. II-B). Parameters come with the plugin.
name: nail_gls
