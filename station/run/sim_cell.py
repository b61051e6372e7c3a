"""Start the virtual cell for a cell configuration and open the station's devices on it.

`--sim` uses this (`open_sim`, `start_cell`; `serve_cell` for `station sim serve`): the
cell's fakes run in a process of their own (`station.sim.process.SimProcess`, which dies
with this one) and the station talks to them over the real transports (the indicator's
pty, HTTP to the fake controller, UDP for EGM), exactly as it talks to a real cell. Tests
of the fakes themselves may keep them in this process (`in_process=True`, and whenever
they record the reads or the wire): `VirtualCell`, whose fakes share this interpreter.
"""

from __future__ import annotations

import dataclasses
from typing import TYPE_CHECKING

from station.config.cell import CellConfig
from station.model.terms.statics import Loads
from station.plan.motion import MotionProfile
from station.robots import load_robot
from station.run.devices import Devices, listen_egm, open_devices
from station.sim.cell import CellFaults, SimSettings, VirtualCell
from station.sim.motion import MotionSettings
from station.sim.process import SimProcess

if TYPE_CHECKING:
    from drivers.abb.egm import EgmListener


def sim_settings(config: CellConfig, *, seed: int | None = None, faults: str | None = None,
                 time_scale: float | None = None, n_poses: int | None = None) -> SimSettings:
    """The virtual cell a configuration describes ([sim] and [geometry]), with overrides;
    n_poses: the collection's plan length (the layout of the gross and creep faults).
    The robot moves as its robot file's [motion] says at [workspace] joint_speed_fraction
    (the planner's model); [sim] speed_deg_s and min_duration_s only for a robot file
    without [motion]."""
    s, g = config.sim, config.geometry
    robot = load_robot(config.robot)
    profile = None if robot.max_speed_deg_s is None else MotionProfile.for_robot(
        robot, config.workspace.joint_speed_fraction)
    return SimSettings(
        seed=s.seed if seed is None else seed,
        robot=config.robot,
        anchor_mm=g.anchor_mm,
        hook_mm=g.hook_mm,
        cable_zero_mm=g.cable_zero_mm,
        length_noise_mm=s.length_noise_mm,
        joint_resolution_deg=s.joint_resolution_deg,
        flange_resolution_mm=s.flange_resolution_mm,
        motion=MotionSettings(
            speed_deg_s=s.speed_deg_s,
            min_duration_s=s.min_duration_s,
            vibration_deg=s.vibration_deg,
            vibration_hz=s.vibration_hz,
            vibration_tau_s=s.vibration_tau_s,
            time_scale=s.time_scale if time_scale is None else time_scale,
            profile=profile,
        ),
        rws_dialect=s.rws_dialect,
        egm_rate_hz=s.egm_rate_hz,
        faults=CellFaults.parse(s.faults if faults is None else faults),
        **({} if n_poses is None else {"n_poses": int(n_poses)}),
        errors=config.errors,
        loads=Loads(None, g.payload_kg, g.payload_com_mm, g.cable_force_n, g.cable_range_mm),
    )


def config_on_cell(config: CellConfig, cell: VirtualCell | SimProcess,
                   egm_port: int = 0) -> CellConfig:
    """The configuration with its device addresses replaced by the running cell's fakes:
    the indicator's pty, the fake controller's URL (and CA file), the EGM port."""
    return dataclasses.replace(
        config,
        indicator=dataclasses.replace(config.indicator, port=cell.device_path),
        rws=dataclasses.replace(config.rws, url=cell.rws_url,
                                ca_file=str(cell.ca_file) if cell.ca_file else None),
        egm=dataclasses.replace(config.egm, port=egm_port),
    )


def start_cell(config: CellConfig, settings: SimSettings, *, record_reads: bool = False,
               record_wire: int = 0, in_process: bool = False
               ) -> tuple[VirtualCell | SimProcess, CellConfig, EgmListener | None]:
    """Start a virtual cell (and, when the joints come from EGM, the listener its EGM
    streams to); returns the cell (a `SimProcess`; a `VirtualCell` in this process with
    `in_process`, `record_reads` or `record_wire`), the configuration pointing at its
    fakes and the listener (None for RWS joints). The caller stops both."""
    egm_listener = None
    if config.joint_source == "egm":
        egm_listener = listen_egm(0, "127.0.0.1")
    egm_port = egm_listener.port if egm_listener else None
    cell: VirtualCell | SimProcess
    try:
        if in_process or record_reads or record_wire:
            cell = VirtualCell(settings, config.register_map())
            try:
                cell.start(egm_port, record_reads=record_reads, record_wire=record_wire)
            except BaseException:
                cell.stop()
                raise
        else:
            cell = SimProcess(settings, config.register_map(), egm_port=egm_port).start()
    except BaseException:
        if egm_listener is not None:
            egm_listener.stop()
        raise
    return cell, config_on_cell(config, cell, egm_port or 0), egm_listener


def open_sim(config: CellConfig, settings: SimSettings, *, attended: bool = False,
             record_reads: bool = False, record_wire: int = 0, in_process: bool = False
             ) -> tuple[VirtualCell | SimProcess, Devices]:
    """Start a virtual cell (`start_cell`) and connect the station's devices to its fakes
    (the same `open_devices` as a real cell); closing the devices stops the EGM listener."""
    cell, on_cell, egm_listener = start_cell(config, settings, record_reads=record_reads,
                                             record_wire=record_wire, in_process=in_process)
    try:
        devices = open_devices(on_cell, attended=attended, egm_listener=egm_listener)
    except BaseException:
        if egm_listener is not None:
            egm_listener.stop()
        cell.stop()
        raise
    if egm_listener is not None:
        devices.on_close(egm_listener.stop)
    return cell, devices


def serve_cell(config: CellConfig, settings: SimSettings, *, egm_port: int | None = None,
               rws_port: int = 0) -> VirtualCell:
    """A virtual cell serving its fakes to other processes (`station sim serve`): the
    indicator on a pty, RWS on 127.0.0.1:rws_port (0: any free port), EGM feedback streamed
    to UDP 127.0.0.1:egm_port (None: no EGM). The caller stops it."""
    cell = VirtualCell(settings, config.register_map())
    try:
        cell.start(egm_port, rws_port=rws_port)
    except BaseException:
        cell.stop()
        raise
    return cell
