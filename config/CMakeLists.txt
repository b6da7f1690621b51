# cablecue_config: YAML configuration loader and validation (yaml-cpp).
# (config library block)
