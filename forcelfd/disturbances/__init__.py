"""Built-in disturbances (plugins of kind ``disturbance``, :class:`forcelfd.scene.Disturbance`).

- ``water_pour`` (:mod:`.pour`): water poured into the held object (``task.water``).
- ``tug`` and ``shake`` (:mod:`.push`): an external force on the held object, a step or a sinusoid.
- ``receptor_fault``, ``force_sensor_fault``, ``camera_dropout`` (:mod:`.faults`): a dead, stuck or NaN receptor
  or fingertip force sensor, dropped camera frames.
"""

from forcelfd.disturbances import faults  # noqa: F401  (registers)
from forcelfd.disturbances import pour  # noqa: F401  (registers)
from forcelfd.disturbances import push  # noqa: F401  (registers)
