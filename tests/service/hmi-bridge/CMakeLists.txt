flatsight_add_test(NAME service_hmi_bridge_register_map SOURCES register_map_test.cpp
  LIBS flatsight::hmi_bridge_modbus LABELS service)
flatsight_add_test(NAME service_hmi_bridge_bridge_state SOURCES bridge_state_test.cpp
  LIBS flatsight::hmi_bridge_modbus LABELS service)
flatsight_add_test(NAME service_hmi_bridge_modbus_server SOURCES modbus_server_test.cpp
  LIBS flatsight::hmi_bridge_modbus LABELS service)
flatsight_add_test(NAME service_hmi_bridge_config SOURCES config_test.cpp
  LIBS flatsight::hmi_bridge_modbus LABELS service)
