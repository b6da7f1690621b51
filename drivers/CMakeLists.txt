# cablecue_drivers: CAN buses, CANopen / CiA 402 master, sensor decoding.
# (drivers library block)
