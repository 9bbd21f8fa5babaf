"""Topic names, QoS profiles, message converters and the MCAP bag writer/reader of the OBM rig."""
