"""Racecar-Gym-style PyBullet track environment (``avlib/RacecarLane-v0``).

Modules, each with one job:

- :mod:`~avlib.envs.racecar.track`: closed centre lines (arc length, projection) and the generated shapes.
- :mod:`~avlib.envs.racecar.texture`: the OpenCV-drawn ground (asphalt, edge lines, dashed centre line, verge).
- :mod:`~avlib.envs.racecar.scene`: PyBullet floor and walls of a generated track.
- :mod:`~avlib.envs.racecar.scene_folder`: loader for Racecar-Gym scene folders (and the ``track`` dispatch).
- :mod:`~avlib.envs.racecar.car`: the MIT racecar with Racecar-Gym's actuators.
- :mod:`~avlib.envs.racecar.camera`: on-board and chase cameras.
- :mod:`~avlib.envs.racecar.progress`: signed progress, laps, wrong way.
- :mod:`~avlib.envs.racecar.env`: the Gymnasium environment.
- :mod:`~avlib.envs.racecar.driver`: a pure-pursuit reference driver and a one-lap demo.

Nothing heavy is imported here, so ``import avlib`` stays fast.
"""
