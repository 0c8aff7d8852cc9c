# PyBullet Franka Panda backend. Parameters come with the plugin.
name: panda
