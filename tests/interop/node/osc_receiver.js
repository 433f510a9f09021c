// An OSC receiver on the npm `osc` package (not posecast's encoder): decodes every datagram
// that arrives on a UDP port and writes it as one JSON line, bundles with their timetag and
// packets, every argument with its type tag and value (floats as the float32 they carried).
//
//   node osc_receiver.js --port PORT --out FILE [--ready FILE]
//
// Runs until SIGTERM/SIGINT; --ready is created once the port is bound. Used by
// tests/bridge/bridge_test.cc for the VMC bundles of posecast-bridge.
'use strict';

const fs = require('fs');
const osc = require('osc');

function parseArgs(argv) {
  const args = {};
  for (let i = 0; i < argv.length; i += 2) args[argv[i].replace(/^--/, '')] = argv[i + 1];
  if (!args.port || !args.out) throw new Error('usage: osc_receiver.js --port PORT --out FILE');
  return args;
}

const args = parseArgs(process.argv.slice(2));
const out = fs.openSync(args.out, 'w');
let packets = 0;
const port = new osc.UDPPort({
  localAddress: '127.0.0.1',
  localPort: Number(args.port),
  metadata: true,
});
port.on('bundle', (bundle, timeTag) => {
  fs.writeSync(out, JSON.stringify({bundle: true, timetag: timeTag, packets: bundle.packets}) + '\n');
  ++packets;
});
port.on('message', (message, timeTag, info) => {
  // The osc package also emits every message of a bundle; only stand-alone ones are written.
  if (timeTag !== undefined) return;
  fs.writeSync(out, JSON.stringify({bundle: false, message}) + '\n');
  ++packets;
});
port.on('error', (err) => {
  process.stderr.write(`osc_receiver: ${err.message}\n`);
});
port.on('ready', () => {
  if (args.ready) fs.writeFileSync(args.ready, 'ready\n');
});
const finish = () => {
  fs.closeSync(out);
  process.stdout.write(`osc_receiver: ${packets} packets\n`);
  process.exit(0);
};
process.on('SIGTERM', finish);
process.on('SIGINT', finish);
port.open();
