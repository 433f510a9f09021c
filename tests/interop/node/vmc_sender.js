// A VMC tracker sender on the npm `osc` package (not posecast's OSC code): replays a file of
// frames, one OSC bundle per frame, as a SteamVR/VMC tracker app sends them.
//
//   node vmc_sender.js --to HOST:PORT --frames FILE --rate HZ
//
// FILE holds one JSON line per frame: {"messages": [{"address": "/VMC/Ext/Tra/Pos",
// "serial": "LHR-1", "values": [px, py, pz, qx, qy, qz, qw]}, ...]}; the values are sent as
// float32 (the file holds float32 values, so they arrive exactly). Exits 0 once every frame
// was sent. Used by tests/interop/vmc_input_test.cc.
'use strict';

const fs = require('fs');
const osc = require('osc');

const args = {};
const argv = process.argv.slice(2);
for (let i = 0; i < argv.length; i += 2) args[argv[i].replace(/^--/, '')] = argv[i + 1];
if (!args.to || !args.frames || !args.rate) {
  process.stderr.write('usage: vmc_sender.js --to HOST:PORT --frames FILE --rate HZ\n');
  process.exit(2);
}
const [host, port] = [args.to.slice(0, args.to.lastIndexOf(':')),
                      Number(args.to.slice(args.to.lastIndexOf(':') + 1))];
const frames = fs.readFileSync(args.frames, 'utf8').split('\n').filter((l) => l.length > 0)
    .map((l) => JSON.parse(l));
const udp = new osc.UDPPort({localAddress: '127.0.0.1', localPort: 0, remoteAddress: host,
                             remotePort: port, metadata: true});
const periodNs = BigInt(Math.round(1e9 / Number(args.rate)));

udp.on('ready', () => {
  const start = process.hrtime.bigint();
  let next = 0;
  const tick = () => {
    while (next < frames.length && process.hrtime.bigint() >= start + BigInt(next) * periodNs) {
      const packets = frames[next].messages.map((m) => ({
        address: m.address,
        args: [{type: 's', value: m.serial}].concat(m.values.map((v) => ({type: 'f', value: v}))),
      }));
      udp.send({timeTag: {raw: [0, 1]}, packets});  // "immediately"
      ++next;
    }
    if (next < frames.length) {
      setTimeout(tick, 1);
    } else {
      process.stdout.write(`vmc_sender: sent ${frames.length} frames\n`);
      setTimeout(() => process.exit(0), 100);
    }
  };
  tick();
});
udp.on('error', (err) => {
  process.stderr.write(`vmc_sender: ${err.message}\n`);
  process.exit(1);
});
udp.open();
