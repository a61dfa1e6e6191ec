"""The ground station's side of the MAVLink link to one vehicle: the link itself,
what it knows of the vehicle (telemetry), and the parameter and mission protocols."""
