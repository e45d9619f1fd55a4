<?xml version="1.0"?>
<!-- malformed on purpose: no links -->
<robot name="bad">
</robot>
