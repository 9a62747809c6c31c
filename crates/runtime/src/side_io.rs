//! The ports and per-hop recorders of one side process (master or slave):
//! it publishes its samples on one hop and receives its peer's on another.
//! Opened and pre-allocated before the loop, so the loop only uses them.

use iceoryx2::prelude::{Node, ZeroCopySend, ipc};
use protocol::{Hop, ServiceQos, open_publisher, open_subscriber};

use crate::RuntimeError;
use crate::ports::{Pub, Sub};
use crate::seqmap::SeqMap;
use crate::stats::{Hist, HopTx, MAX_E2E_NS, RxHop};

pub(crate) struct SideIo<
    Tx: ZeroCopySend + core::fmt::Debug + 'static,
    Rx: ZeroCopySend + core::fmt::Debug + 'static,
> {
    pub tx_pub: Pub<Tx>,
    pub rx_sub: Sub<Rx>,
    /// Received-hop counters, validator and IPC-latency histogram.
    pub rx: RxHop,
    /// Sent-hop counters.
    pub tx: HopTx,
    /// Sequence numbers published (soak accounting).
    pub tx_seq: SeqMap,
    /// End-to-end delay: peer's send to this side's use of the sample.
    pub e2e: Hist,
}

impl<Tx, Rx> SideIo<Tx, Rx>
where
    Tx: ZeroCopySend + core::fmt::Debug + 'static,
    Rx: ZeroCopySend + core::fmt::Debug + 'static,
{
    /// `tx_hz` / `rx_hz`: rates of this side's and the peer's samples, which
    /// size the sequence maps for a run of `duration_s`.
    #[allow(clippy::too_many_arguments)]
    pub fn open(
        node: &Node<ipc::Service>,
        ns: &str,
        tx_hop: Hop,
        rx_hop: Hop,
        tx_hz: f64,
        rx_hz: f64,
        duration_s: f64,
        e2e_name: &str,
    ) -> Result<Self, RuntimeError> {
        Ok(Self {
            tx_pub: open_publisher(node, ns, tx_hop.service(), &ServiceQos::DATA)?,
            rx_sub: open_subscriber(node, ns, rx_hop.service(), &ServiceQos::DATA)?,
            rx: RxHop::new(rx_hop, SeqMap::capacity_for(duration_s, rx_hz))?,
            tx: HopTx::new(tx_hop),
            tx_seq: SeqMap::new(SeqMap::capacity_for(duration_s, tx_hz)),
            e2e: Hist::new(e2e_name, MAX_E2E_NS)?,
        })
    }
}
