"""The operator console: a live web page to run a rig (a board or the virtual rig).

Layer: beside :mod:`cablescaffold.cli`, above :mod:`cablescaffold.realtime` (it drives the
rig through one :class:`~cablescaffold.realtime.session.Session`) and the model (every jog
target and every scenario is checked with :func:`~cablescaffold.model.workspace.check_motion`
before anything is sent).

- :mod:`.backend`: :class:`~.backend.RigConsole`, the host side: the session, the commands
  (connect, home, arm, disarm, jog, run, stop, clear, emergency stop), the checks, the runs
  (written as ``cablescaffold run`` writes them) and the compact live state;
- :mod:`.auth`: the token of a non-loopback bind, the Host/Origin checks, the controlling
  client's lease;
- :mod:`.server`: the web application (FastAPI): the page, ``/api/status``, the live
  websocket (one broadcast task at a fixed rate; a slow client's old states are dropped and
  counted), downloads;
- ``static/``: the page (plain JavaScript, canvas; no framework, nothing fetched from
  elsewhere);
- ``python -m cablescaffold.console`` (``cablescaffold console``): the command.
"""
