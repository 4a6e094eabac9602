"""The SSOMotion visual debugger: a pyvista + Qt application over a GUI-free :class:`Session`.

Layers, bottom up (each imports only the ones above it in this list):

* :mod:`viewer.geometry`, :mod:`viewer.picking`, :mod:`viewer.body`, :mod:`viewer.motion`,
  :mod:`viewer.maps`, :mod:`viewer.penetration` - numpy helpers: display meshes, ray
  picking, posed bodies, motion files, map images, penetration adapters. No window, no Qt.
* :mod:`viewer.protocol` - the rollout request a session sends a synthesis backend (the
  events it gets back are the library's, :mod:`ssomotion.synthesis.events`);
  :mod:`viewer.backend` - that backend: it starts a :mod:`ssomotion.synthesis` rollout for a
  request and hands its events on as they are.
* :mod:`viewer.changes` - the change notifications and status line; :mod:`viewer.clicks` -
  click vs drag, click results.
* :mod:`viewer.playback`, :mod:`viewer.layers`, :mod:`viewer.analysis`,
  :mod:`viewer.rollout_driver` - the parts of a session: playback, display options,
  penetration analysis of the motion, rollouts (applying the library's events).
* :mod:`viewer.session` - :class:`~viewer.session.Session`: all state and commands, change
  notifications; the composition of the parts above, forwarding their commands. Tested
  without Qt.
* :mod:`viewer.renderables` - pyvista actors drawn from a session; works on any
  ``pyvista.Plotter`` (the Qt interactor or an off-screen plotter), so headless rendering
  goes through the same code.
* :mod:`viewer.window`, :mod:`viewer.widgets`, :mod:`viewer.worker` - the Qt main window;
  it only wires widgets to the session. :mod:`viewer.interactor` - the 3D view's widget (a
  pyvista plotter in a native child window on X11, pyvistaqt's elsewhere).
* :mod:`viewer.app`, :mod:`viewer.display` - ``ssomotion view``: display detection (or a private
  Xvfb), screenshot, off-screen fallback. :mod:`viewer.bench` - ``ssomotion bench viewer``.
"""
