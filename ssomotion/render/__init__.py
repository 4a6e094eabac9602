"""Headless scene views shared by the viewer and the videos: the follow camera
(:mod:`ssomotion.render.camera`: it keeps a body in view and never stands inside a wall)
and the wall cut-away (:mod:`ssomotion.render.cutaway`: the wall faces on the camera's side
of the room are left out), both pure numpy over a :class:`~ssomotion.occupancy.SceneOccupancy`;
and the off-screen pyvista pieces every headless picture draws with
(:mod:`ssomotion.render.offscreen`: the body colour, meshes, a scene split into shown and
wall faces, atomic screenshots), used by the pose gallery, the data strips, the videos and
the contact sheets. The viewer draws live with its own actors, from the same camera and
cut-away."""
