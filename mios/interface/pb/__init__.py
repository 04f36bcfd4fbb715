"""Generated protobuf/gRPC stubs (mios.v1); regenerate: python -m mios.interface.protogen."""
