"""avlib's task on the real VISTA 2.0.6 simulator (the optional ``vista`` extra: ``make vista``).

Nothing here is imported by ``import avlib``: the environment is registered by an entry-point string, and the
modules that touch ``vista`` load it through :func:`avlib.envs.vista_real.compat.import_vista`, which applies
the numpy-2 shim, puts an ``ffmpeg`` binary on ``PATH`` and selects headless EGL rendering first.
"""
