"""File adapters: scene YAML (:mod:`.scene_file`), URDF (:mod:`.urdf`), mesh files
(:mod:`.mesh_files`), the bundled scenes (:mod:`.bundled`) and value parsing shared
by the command line (:mod:`.units`). They produce the plain specs and arrays of
:mod:`muscle_ros.model.spec` that the core compiles; the core never imports them.
"""
