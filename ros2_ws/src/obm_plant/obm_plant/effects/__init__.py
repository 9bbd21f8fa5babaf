"""Hardware effects of the ``lab`` rig profile (issue 20), each in its own ROS-free module with
physical units and its equations:

* :mod:`.friction`      — LuGre stick–slip joint friction (Coulomb + Stribeck + viscous)
* :mod:`.motor`         — servo amplifier: current-loop lag, torque-constant error, I²t foldback
* :mod:`.delay`         — the digital loop's input/output delay (a fraction of Ts, or a full sample)
* :mod:`.encoder_noise` — encoder edge noise (a count flickering at a boundary)
* :mod:`.compliance`    — link-2 transmission compliance (two-mass joint)

:mod:`obm_plant.lab` composes them into the lab plant (:class:`obm_plant.lab.LabPlant`); the ``ideal``
profile does not touch any of them.
"""
