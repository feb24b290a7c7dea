"""The live 3D view of the pedestal (viser), a component of the service on its own port.

:mod:`.server` (``run_viewer``: the component, its scene, panel and the client served at
``/view3d/``) is what the app starts; :mod:`.poses` and :mod:`.trail` are pure (poses from the
kinematics, the boresight's trail), :mod:`.scene` and :mod:`.meshes` build the scene,
:mod:`.panel` is the GUI beside it (ESTOP, numbers, go-to, through the CommandService),
:mod:`.guard` applies the console's door policy to viser's handshake and :mod:`.client` serves
viser's browser client.
"""
