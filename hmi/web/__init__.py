"""The workbench (``hmi ui``): a local web app for therapists, caregivers and users, on top of
the composition root like the command line - it reads the live event stream and calls the same
functions as the commands (``hmi.app``), never a second implementation. ``security`` guards
every request, ``api`` maps the JSON API and the live WebSocket onto ``hmi.app``, ``server``
starts it on the loopback address."""
