# colcon environment hook: put lib/heli_bringup (where the heli executable lands, for ros2 run) on PATH
_colcon_prepend_unique_value PATH "$COLCON_CURRENT_PREFIX/lib/heli_bringup"
