"""Simulated subplane flight controllers (PX4's multicopter stack), ROS-free.

``params`` (config/autopilot.yaml), ``attitude`` (attitude loop), ``rate`` (rate loop),
``mixer`` (quad-X control allocation), ``sensors`` (gyro and attitude estimate),
``flight_controller`` (one subplane's autopilot), ``chain`` (controller -> bridge mapping ->
autopilots -> plant for ``scenario --actuation autopilot``). See docs/deploy_path.md.
"""
