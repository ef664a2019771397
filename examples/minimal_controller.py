"""The smallest complete Python controller: ask the daemon for one grasp of a sample object and
print it, over iceoryx2's Python binding (PyPI iceoryx2 0.10.0) and the generated layouts in
examples/partdex_ipc.py. The full controller (liveness checks, refinement and sampler options,
reload) is examples/controller.py; the protocol is docs/IPC.md.

    partdex-infer serve &
    tools/.venv/bin/python examples/minimal_controller.py weights/objects/mug.ply use [PREFIX]
"""

import ctypes
import sys
import time

import iceoryx2 as iox2

import controller as ctl  # examples/controller.py: PLY reading and request filling
import partdex_ipc as ipc

path = sys.argv[1] if len(sys.argv) > 1 else "weights/objects/mug.ply"
task = sys.argv[2] if len(sys.argv) > 2 else "use"
prefix = sys.argv[3] if len(sys.argv) > 3 else ipc.DEFAULT_PREFIX
category, labels, points, mask = ctl.read_ply(path)

# a node in the daemon's IPC root ($PARTDEX_IPC_ROOT or /tmp/partdex-<uid>), then the services
node = iox2.NodeBuilder.new().config(ipc.ipc_config(iox2)).create(iox2.ServiceType.Ipc)
names = ipc.service_names(prefix)
open_service = lambda n: node.service_builder(iox2.ServiceName.new(names[n]))
client = open_service("grasp").request_response(ipc.GraspRequest, ipc.GraspResponse).open() \
    .client_builder().create()
wake_daemon = open_service("request_event").event().open().notifier_builder().create()

# write the request in place into shared memory
loaned = client.loan_uninit()
req = loaned.payload().contents
ctypes.memset(ctypes.addressof(req), 0, ctypes.sizeof(req))  # zeros: the defaults
req.schema_version = ipc.SCHEMA_VERSION
ctl.fill_cloud(req, category, task, labels, points, mask)
req.samples_per_part = 2
req.client_id, req.request_id = 1, 1
req.deadline_us = ipc.monotonic_us() + 2_000_000  # no use to us after 2 s
pending = loaned.assume_init().send()
wake_daemon.notify()

# wait for the answer (the full controller also watches the daemon's liveness)
start = time.monotonic()
while (reply := pending.receive()) is None:
    if time.monotonic() - start > 10:
        sys.exit("no answer within 10 s")
    time.sleep(0.001)
r = ipc.GraspResponse.from_buffer_copy(ctypes.string_at(reply.payload_ptr, ctypes.sizeof(ipc.GraspResponse)))
reply.delete()
if r.status != ipc.Status.Ok:
    sys.exit(f"daemon answered {ipc.Status(r.status).name}: {ctl.read_str(r.error)}")
wrist = [round(x, 4) for x in r.best_joints[0]]
print(f"grasp on `{labels[r.best_part]}` (E = {r.best_e:.3f}), wrist at {wrist} m, "
      f"engine {r.timings_us[ipc.TIMING_ENGINE_TOTAL] // 1000} ms")
print("MANO parameters:", [round(x, 4) for x in r.best_grasp])
