// A posecast client written as a Node user would write one: @grpc/grpc-js and
// @grpc/proto-loader (protobufjs) on nothing but proto/. Run by node_client_test.cc:
//
//   node subscribe_client.js --server HOST:PORT --proto-dir DIR --actor NAME --count N --out FILE
//
// Checks health (SERVING), fetches the actor's skeleton (GetSkeleton), subscribes, and writes the
// first N poses it decodes as JSON lines to FILE: sequence, every stage stamp (as decimal strings:
// int64 does not fit a JS number), the DOF count, the first and last DOF values, status and
// solver stats. It fails (exit 1, naming the pose and the field) when a pose lacks a stamp, the
// stamps are out of stage order, or its DOF count differs from the skeleton's. The C++ test then
// compares every value with what the C++ SDK received.
'use strict';

const fs = require('fs');
const path = require('path');
const grpc = require('@grpc/grpc-js');
const protoLoader = require('@grpc/proto-loader');

function parseArgs(argv) {
  const args = {};
  for (let i = 0; i < argv.length; i += 2) {
    if (!argv[i].startsWith('--') || i + 1 >= argv.length) {
      throw new Error(`expected --flag value pairs, got '${argv[i]}'`);
    }
    args[argv[i].slice(2)] = argv[i + 1];
  }
  for (const required of ['server', 'proto-dir', 'actor', 'count', 'out']) {
    if (!(required in args)) throw new Error(`missing --${required}`);
  }
  return args;
}

function fail(message) {
  process.stderr.write(`subscribe_client: ${message}\n`);
  process.exit(1);
}

function main() {
  const args = parseArgs(process.argv.slice(2));
  const count = Number(args.count);
  const options = {keepCase: true, longs: String, enums: String, defaults: true, oneofs: true,
                   includeDirs: [args['proto-dir']]};
  const definition = protoLoader.loadSync(
      ['posecast/v1/posecast.proto', 'grpc/health/v1/health.proto'], options);
  const loaded = grpc.loadPackageDefinition(definition);
  const credentials = grpc.credentials.createInsecure();
  const posecast = new loaded.posecast.v1.PoseCast(args.server, credentials);
  const health = new loaded.grpc.health.v1.Health(args.server, credentials);
  const deadline = () => new Date(Date.now() + 10000);

  health.Check({service: ''}, {deadline: deadline()}, (err, reply) => {
    if (err) fail(`health: ${err.message}`);
    if (reply.status !== 'SERVING') fail(`health: ${reply.status}`);
    posecast.GetSkeleton({actor: args.actor}, {deadline: deadline()}, (err2, skeleton) => {
      if (err2) fail(`GetSkeleton: ${err2.message}`);
      subscribe(posecast, args, count, skeleton.dofs.length);
    });
  });
}

function subscribe(posecast, args, count, numDofs) {
  const out = fs.openSync(args.out, 'w');
  let received = 0;
  const call = posecast.Subscribe({actor: args.actor, wait_for_actor: true, queue_size: 1024});
  process.stdout.write(`subscribed ${args.actor} (${numDofs} dofs)\n`);
  call.on('data', (frame) => {
    const t = frame.timestamps;
    const stamps = ['capture_ns', 'received_ns', 'dequeued_ns', 'solved_ns', 'sent_ns'];
    for (let k = 0; k < stamps.length; ++k) {
      if (BigInt(t[stamps[k]]) <= 0n) {
        fail(`pose ${frame.sequence}: timestamps.${stamps[k]} is ${t[stamps[k]]}`);
      }
      if (k > 0 && BigInt(t[stamps[k]]) < BigInt(t[stamps[k - 1]])) {
        fail(`pose ${frame.sequence}: timestamps.${stamps[k]} ${t[stamps[k]]} before ` +
             `${stamps[k - 1]} ${t[stamps[k - 1]]}`);
      }
    }
    if (frame.dof_values.length !== numDofs) {
      fail(`pose ${frame.sequence}: ${frame.dof_values.length} dof values, skeleton has ${numDofs}`);
    }
    const s = frame.status;
    fs.writeSync(out, JSON.stringify({
      sequence: frame.sequence,
      timestamps: t,
      dof_count: frame.dof_values.length,
      dof_first: frame.dof_values[0],
      dof_last: frame.dof_values[numDofs - 1],
      sites_valid: s.sites_valid,
      solver: s.solver,
      synth_total_s: s.synth_total_s,
      delivered_total: frame.delivered_total,
    }) + '\n');
    if (++received === count) {
      fs.closeSync(out);
      call.cancel();
      process.stdout.write(`received ${received} poses\n`);
      process.exit(0);
    }
  });
  call.on('error', (err) => {
    if (received < count) fail(`Subscribe: ${err.message} after ${received} poses`);
  });
}

main();
