"""The scene side of the solvers: what the add-on and the scripts build, draw and read, as plain arrays.

None of these is a stage of a strike (``solvers.strike.plan_strike`` and the head-first planner import
none of them); they are the numbers the Blender side would otherwise have to compute itself.

Modules
-------
``meshes``        vertices and faces of the built-in fighter's body, the flail and the target;
``fighter_rig``   the built-in fighter: its rest pose and role map (FIGHTER_ROLES), height, body mesh;
``bone_maps``     role -> bone-name presets (fighter, Rigify, Mixamo) and AUTO detection: how the scene's
                  bone names become the role map a ``Rig`` carries into the solver;
``target_shape``  a target's capsule when the scene does not give it, and the capsule drawn for one;
``camera``        a camera framing the fighter, the flail's sweep and the target, for previews;
``onion``         onion-skin stills: which frames to ghost, compositing, image checks;
``plan_view``     what the live preview draws of a planned strike.

This package's ``__init__`` imports nothing.
"""
