"""MAVLink 2 message signing, shared by ``sim_vehicle`` and ``gcs_estimator`` (which share nothing else).

A neutral package, like ``confschema``: it imports neither product package, and both import it
(``from mavsign.signing import Signing, read_key_file``). Pure code: no socket, the clock injected.
"""
