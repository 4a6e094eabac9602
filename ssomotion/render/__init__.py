"""Headless scene views shared by the viewer and the videos: the follow camera
(:mod:`ssomotion.render.camera`: it keeps a body in view and never stands inside a wall)
and the wall cut-away (:mod:`ssomotion.render.cutaway`: the wall faces on the camera's side
of the room are left out). Pure numpy over a :class:`~ssomotion.occupancy.SceneOccupancy`;
the drawing itself is pyvista's, in :mod:`ssomotion.synthesis.video` and ``viewer``."""
