"""How the graph is started (what launch files and ``*_bringup`` packages are for in ROS).

``graphs`` (which nodes, which config files, stop order — as data), ``paths`` (where config and
runs live), ``orchestrate`` (start, watch, stop), ``bench``, ``bag_tools`` / ``from_messages``
(report, rerun, info from a bag), ``services`` (parameter and driver service clients), and
``cli`` (the ``heli`` command: thin verbs over those; nothing imports it).
"""
