"""The real-time side: the Python bridge (:mod:`~tlsmc.rt.bridge` its timing,
:mod:`~tlsmc.rt.bridge_cli` ``tlsmc bridge``, :mod:`~tlsmc.rt.bridge_outputs` its files and exit
status) over the links (:mod:`~tlsmc.rt.links` UDP and serial, :mod:`~tlsmc.rt.franka` libfranka,
:mod:`~tlsmc.rt.ros2` with :mod:`~tlsmc.rt.ros2_cli` ROS 2 topics, :mod:`~tlsmc.rt.rosbag_cli` the
``--bag`` log), ``tlsmc target`` (:mod:`~tlsmc.rt.target`), and the options of tlsmc-rt's one
table in argparse (:mod:`~tlsmc.rt.cli_options`); below them SIGTERM as Ctrl-C
(:mod:`~tlsmc.rt.sigterm`). The loop itself is Rust (``tlsmc._tlsmc``,
crates/tlsmc-rt); docs/bridge.md."""
