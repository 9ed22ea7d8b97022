"""pam_driver's ``/diagnostics`` statuses: lifecycle, control loop, safety, device watchdog,
inputs and commander.

A mixin of :class:`bip_ros.ros.nodes.pam_driver.PamDriver`: each ``_diag_*`` reads the
driver's state and returns ``(level, message, values)`` for :class:`~bip_ros.ros.diagnostics.Diagnostics`.
"""
from __future__ import annotations

import time

from bip_ros.control.watchdog import SafetyState
from bip_ros.ros.diagnostics import Diagnostics, inputs_status

__all__ = ['DriverStatus']


class DriverStatus:
    """The driver's diagnostics statuses (see the module doc)."""

    def _diag_lifecycle(self):
        state = self.lifecycle_state
        text = {'active': 'active: following /pam/reference',
                'holding': 'inactive: holding the safe pressure',
                'inactive': 'inactive: configured, valves not commanded'}.get(state, state)
        level = Diagnostics.OK if state == 'active' else Diagnostics.WARN
        if self.transition_error and state == 'unconfigured':
            level, text = Diagnostics.ERROR, f'unconfigured: {self.transition_error}'
        return level, text, {'state': state, 'last_error': self.transition_error or 'none'}

    def _loop_silent_s(self) -> float:
        """Seconds the control loop has not ticked beyond 20 periods (0.0 when it ticks)."""
        if self.loop is None or self.loop.stats.t_last is None:
            return 0.0
        silent = time.monotonic() - self.loop.stats.t_last
        return silent if silent > 20.0 / self.p['rate_hz'] else 0.0

    def _diag_loop(self):
        if self.loop is None or not self.loop.running:
            return Diagnostics.STALE, f'not running ({self.lifecycle_state})', {
                'valve_commands_sent': self.valve_commands_sent}
        s = self.loop.stats.summary()
        level = Diagnostics.OK
        if s['rate_hz'] < 0.9 * self.p['rate_hz'] or s['errors']:
            level = Diagnostics.WARN
        silent = self._loop_silent_s()
        if silent > 0.0:
            return Diagnostics.ERROR, f'not ticking for {silent:.1f} s', {
                **s, 'valve_commands_sent': self.valve_commands_sent}
        return level, f'{s["rate_hz"]:.1f} Hz', {**s, 'valve_commands_sent':
                                                  self.valve_commands_sent}

    def _diag_safety(self):
        if self.supervisor is None:
            return Diagnostics.STALE, 'not configured', {'state': self.lifecycle_state}
        now = time.monotonic()
        with self._lock:
            state = self.supervisor.state
            faults = self.supervisor.faults(now)
            held = self.supervisor.state_age(now)
            c = self.limiter.counters
            vals = {'state': state.value, 'faults': '; '.join(faults) or 'none',
                    'clamp_hits': c.clamp_hits, 'rate_hits': c.rate_hits,
                    'nonfinite_hits': c.nonfinite_hits, 'shape_hits': c.shape_hits,
                    'dt_hits': c.dt_hits, 'reseed_hits': c.reseed_hits,
                    'time_to_safe_bound_s': self.time_to_safe_bound_s(),
                    'state_for_s': round(held, 3), 'reference_link': self.reference_link,
                    'resubscribed': self.resubscribed}
        level = {SafetyState.OK: Diagnostics.OK, SafetyState.ESTOP: Diagnostics.ERROR}.get(
            state, Diagnostics.WARN)
        if faults and level is Diagnostics.OK:
            level = Diagnostics.WARN        # a fault in its first tick, before the state moved
        text = state.value
        if faults:
            text = f'{state.value} for {held:.1f} s: ' + '; '.join(faults)
        if self.reference_link.startswith(('cannot', 'resubscribed')):
            text += f' ({self.reference_link})'
        return level, text, vals

    def _diag_device(self):
        level = (Diagnostics.OK if self.device_watchdog.startswith(('armed', 'sim backend'))
                 else Diagnostics.WARN)
        return level, self.device_watchdog, {'device_timeout_s': self.p['device_timeout_s']}

    def _diag_inputs(self):
        return inputs_status(self.inputs)

    def _diag_commander(self):
        c = self.commander
        if c is None:
            return Diagnostics.STALE, f'not following /pam/reference ({self.lifecycle_state})', {}
        vals = c.status()
        if c.fault:
            return Diagnostics.ERROR, c.fault, vals
        if c.faults_seen:
            return Diagnostics.WARN, f'one publisher now; seen before: {c.first_fault}', vals
        return Diagnostics.OK, f'{len(c.publishers)} publisher(s) on {c.topic}', vals
