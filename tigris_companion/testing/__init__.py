"""Test tools that ship with the package, so a user can hold their own vehicle to the contract.

- ``vehicle_contract``: what any vehicle endpoint must do for the companion, as functions taking
  the companion-side connection URL (``check_all(url)``); the test vehicle, the JSBSim SITL and a
  real ArduPlane are held to it.
- ``fake_vehicle``: an independent test vehicle written directly on pymavlink's ``mavutil`` (the
  oracle: it shares only each autopilot's storage model with the product), with faults.
- ``loopback``: a seeded lossy UDP proxy and a mission-protocol-only vehicle endpoint.
- ``plan_builders``: plan.json dicts and their mission files built without a planner.

Nothing here runs on import; the tests and the upload benchmark use these modules.
"""
