"""Control tables of the devices a TurtleBot3 host talks to.

Two devices matter:

* the **XL430-W250-T** wheel motor (model number 1060), addressed directly through a U2D2
  adapter: ROBOTIS e-Manual, "XL430-W250-T", https://emanual.robotis.com/docs/en/dxl/x/xl430-w250/
  (Control Table of EEPROM Area / RAM Area);
* the **OpenCR** board running the stock TurtleBot3 firmware (``turtlebot3_core``), a
  Protocol 2.0 slave with ID 200 at 1 Mbps and model number ``0x5000``. Its addresses are
  those of the firmware's ``enum ControlTableItemAddr`` in ROBOTIS-GIT/OpenCR,
  ``arduino/opencr_arduino/opencr/libraries/turtlebot3_ros2/src/turtlebot3/turtlebot3.cpp``
  (``ID_DXL_SLAVE = 200``, ``MODEL_NUM_DXL_SLAVE = 0x5000``, ``HEARTBEAT_TIMEOUT_MS = 500``),
  which the ROS 2 node mirrors in ROBOTIS-GIT/turtlebot3,
  ``turtlebot3_node/include/turtlebot3_node/control_table.hpp``. The velocity command
  block (150..173) holds six int32 in units of 0.01 m/s and 0.01 rad/s (the node writes
  ``linear.x * 100`` and ``angular.z * 100``); present wheel velocities are raw XL430 units
  (0.229 rpm) and present positions raw encoder ticks, both int32.

Each table is a tuple of :class:`ControlItem`; look items up by name (``table["goal_velocity"]``).
"""

from __future__ import annotations

from dataclasses import dataclass

from workbench.errors import WorkbenchError

__all__ = [
    "ControlItem",
    "ControlTable",
    "XL430_W250_T",
    "OPENCR_TURTLEBOT3",
    "XL430_MODEL_NUMBER",
    "OPENCR_MODEL_NUMBER",
    "OPENCR_ID",
    "OPENCR_HEARTBEAT_TIMEOUT_S",
    "OPENCR_MODEL_INFO_BURGER",
]

XL430_MODEL_NUMBER = 1060
OPENCR_MODEL_NUMBER = 0x5000
OPENCR_ID = 200
OPENCR_HEARTBEAT_TIMEOUT_S = 0.5
OPENCR_MODEL_INFO_BURGER = 1


@dataclass(frozen=True)
class ControlItem:
    """One entry of a control table.

    Attributes
    ----------
    name : str
        Snake-case name (``goal_velocity``).
    address : int
        First byte's address.
    size : int
        Length in bytes (1, 2 or 4), little endian.
    writable : bool
        Whether the host may write it.
    signed : bool
        Two's-complement value.
    eeprom : bool
        EEPROM area: on an XL430 it can only be written with the torque off.
    default : int
        Value after power-up.
    unit : str
        Physical unit of one count, as the e-Manual gives it.
    """

    name: str
    address: int
    size: int
    writable: bool = False
    signed: bool = False
    eeprom: bool = False
    default: int = 0
    unit: str = ""

    def encode(self, value: int) -> bytes:
        """The item's bytes for ``value`` (little endian)."""
        return int(value).to_bytes(self.size, "little", signed=self.signed)

    def decode(self, data: bytes | bytearray | list[int]) -> int:
        """The value of the item's bytes."""
        return int.from_bytes(bytes(data[: self.size]), "little", signed=self.signed)


@dataclass(frozen=True)
class ControlTable:
    """A device's control table: its model number and its items."""

    name: str
    model_number: int
    items: tuple[ControlItem, ...]
    size: int

    def __getitem__(self, name: str) -> ControlItem:
        for item in self.items:
            if item.name == name:
                return item
        import difflib

        close = difflib.get_close_matches(name, [i.name for i in self.items], n=1)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise WorkbenchError(f"{self.name} has no control item {name!r}{hint}")

    def __contains__(self, name: object) -> bool:
        return any(item.name == name for item in self.items)

    def writable(self, address: int, length: int) -> bool:
        """Whether every byte of ``[address, address + length)`` belongs to a writable item."""
        for a in range(address, address + length):
            item = self.item_at(a)
            if item is None or not item.writable:
                return False
        return True

    def item_at(self, address: int) -> ControlItem | None:
        """The item that holds byte ``address``, or ``None``."""
        for item in self.items:
            if item.address <= address < item.address + item.size:
                return item
        return None


def _xl430_items() -> tuple[ControlItem, ...]:
    C = ControlItem
    return (
        # EEPROM area
        C("model_number", 0, 2, eeprom=True, default=XL430_MODEL_NUMBER),
        C("model_information", 2, 4, eeprom=True),
        C("firmware_version", 6, 1, eeprom=True, default=46),
        C("id", 7, 1, True, eeprom=True, default=1),
        C("baud_rate", 8, 1, True, eeprom=True, default=1),
        C("return_delay_time", 9, 1, True, eeprom=True, default=250, unit="2 us"),
        C("drive_mode", 10, 1, True, eeprom=True),
        C("operating_mode", 11, 1, True, eeprom=True, default=3),
        C("secondary_id", 12, 1, True, eeprom=True, default=255),
        C("protocol_type", 13, 1, True, eeprom=True, default=2),
        C("homing_offset", 20, 4, True, True, eeprom=True, unit="0.088 deg"),
        C("moving_threshold", 24, 4, True, eeprom=True, default=10, unit="0.229 rpm"),
        C("temperature_limit", 31, 1, True, eeprom=True, default=72, unit="1 degC"),
        C("max_voltage_limit", 32, 2, True, eeprom=True, default=140, unit="0.1 V"),
        C("min_voltage_limit", 34, 2, True, eeprom=True, default=60, unit="0.1 V"),
        C("pwm_limit", 36, 2, True, eeprom=True, default=885),
        C("velocity_limit", 44, 4, True, eeprom=True, default=265, unit="0.229 rpm"),
        C("max_position_limit", 48, 4, True, eeprom=True, default=4095),
        C("min_position_limit", 52, 4, True, eeprom=True, default=0),
        C("shutdown", 63, 1, True, eeprom=True, default=52),
        # RAM area
        C("torque_enable", 64, 1, True),
        C("led", 65, 1, True),
        C("status_return_level", 68, 1, True, default=2),
        C("registered_instruction", 69, 1),
        C("hardware_error_status", 70, 1),
        C("velocity_i_gain", 76, 2, True, default=1000),
        C("velocity_p_gain", 78, 2, True, default=100),
        C("position_d_gain", 80, 2, True),
        C("position_i_gain", 82, 2, True),
        C("position_p_gain", 84, 2, True, default=640),
        C("feedforward_2nd_gain", 88, 2, True),
        C("feedforward_1st_gain", 90, 2, True),
        C("bus_watchdog", 98, 1, True, True, unit="20 ms"),
        C("goal_pwm", 100, 2, True, True),
        C("goal_velocity", 104, 4, True, True, unit="0.229 rpm"),
        C("profile_acceleration", 108, 4, True, unit="214.577 rev/min^2"),
        C("profile_velocity", 112, 4, True, unit="0.229 rpm"),
        C("goal_position", 116, 4, True, True, unit="1 pulse"),
        C("realtime_tick", 120, 2, unit="1 ms"),
        C("moving", 122, 1),
        C("moving_status", 123, 1),
        C("present_pwm", 124, 2, signed=True),
        C("present_load", 126, 2, signed=True, unit="0.1 %"),
        C("present_velocity", 128, 4, signed=True, unit="0.229 rpm"),
        C("present_position", 132, 4, signed=True, unit="1 pulse"),
        C("velocity_trajectory", 136, 4, signed=True, unit="0.229 rpm"),
        C("position_trajectory", 140, 4, signed=True, unit="1 pulse"),
        C("present_input_voltage", 144, 2, default=120, unit="0.1 V"),
        C("present_temperature", 146, 1, default=30, unit="1 degC"),
    )


def _opencr_items() -> tuple[ControlItem, ...]:
    C = ControlItem
    return (
        C("model_number", 0, 2, default=OPENCR_MODEL_NUMBER),
        C("model_information", 2, 4, default=OPENCR_MODEL_INFO_BURGER),
        C("firmware_version", 6, 1, default=1),
        C("id", 7, 1, default=OPENCR_ID),
        C("baud_rate", 8, 1, default=3),
        C("millis", 10, 4, unit="1 ms"),
        C("micros", 14, 4, unit="1 us"),
        C("device_status", 18, 1, signed=True),
        C("heartbeat", 19, 1, True),
        C("user_led_1", 20, 1, True),
        C("user_led_2", 21, 1, True),
        C("user_led_3", 22, 1, True),
        C("user_led_4", 23, 1, True),
        C("button_1", 26, 1),
        C("button_2", 27, 1),
        C("bumper_1", 28, 1),
        C("bumper_2", 29, 1),
        C("illumination", 30, 4),
        C("ir", 34, 4),
        C("sonar", 38, 4, unit="float32"),
        C("battery_voltage", 42, 4, default=1200, unit="0.01 V"),
        C("battery_percentage", 46, 4, default=10000, unit="0.01 %"),
        C("sound", 50, 1, True),
        C("imu_recalibration", 59, 1, True),
        C("imu_angular_velocity_x", 60, 4, unit="float32 rad/s"),
        C("imu_angular_velocity_y", 64, 4, unit="float32 rad/s"),
        C("imu_angular_velocity_z", 68, 4, unit="float32 rad/s"),
        C("imu_linear_acceleration_x", 72, 4, unit="float32 m/s^2"),
        C("imu_linear_acceleration_y", 76, 4, unit="float32 m/s^2"),
        C("imu_linear_acceleration_z", 80, 4, unit="float32 m/s^2"),
        C("imu_magnetic_x", 84, 4, unit="float32"),
        C("imu_magnetic_y", 88, 4, unit="float32"),
        C("imu_magnetic_z", 92, 4, unit="float32"),
        C("imu_orientation_w", 96, 4, unit="float32"),
        C("imu_orientation_x", 100, 4, unit="float32"),
        C("imu_orientation_y", 104, 4, unit="float32"),
        C("imu_orientation_z", 108, 4, unit="float32"),
        C("present_current_left", 120, 4, signed=True),
        C("present_current_right", 124, 4, signed=True),
        C("present_velocity_left", 128, 4, signed=True, unit="0.229 rpm"),
        C("present_velocity_right", 132, 4, signed=True, unit="0.229 rpm"),
        C("present_position_left", 136, 4, signed=True, unit="1 pulse"),
        C("present_position_right", 140, 4, signed=True, unit="1 pulse"),
        C("motor_torque_enable", 149, 1, True),
        C("cmd_velocity_linear_x", 150, 4, True, True, unit="0.01 m/s"),
        C("cmd_velocity_linear_y", 154, 4, True, True, unit="0.01 m/s"),
        C("cmd_velocity_linear_z", 158, 4, True, True, unit="0.01 m/s"),
        C("cmd_velocity_angular_x", 162, 4, True, True, unit="0.01 rad/s"),
        C("cmd_velocity_angular_y", 166, 4, True, True, unit="0.01 rad/s"),
        C("cmd_velocity_angular_z", 170, 4, True, True, unit="0.01 rad/s"),
        C("profile_acceleration_left", 174, 4, True, unit="214.577 rev/min^2"),
        C("profile_acceleration_right", 178, 4, True, unit="214.577 rev/min^2"),
    )


#: XL430-W250-T, e-Manual control table (Protocol 2.0, firmware v45+).
XL430_W250_T = ControlTable("XL430-W250-T", XL430_MODEL_NUMBER, _xl430_items(), 147)

#: OpenCR with the stock TurtleBot3 (ROS 2) firmware, ID 200.
OPENCR_TURTLEBOT3 = ControlTable(
    "OpenCR turtlebot3_core", OPENCR_MODEL_NUMBER, _opencr_items(), 182
)
