//! DCA1000 data packets recorded with tcpdump or Wireshark (pcap or pcapng): extract the UDP
//! payloads sent to the data port, to feed a [`super::udp::DatagramReassembler`].

use std::io::{Cursor, Read};

use etherparse::{SlicedPacket, TransportSlice};
use pcap_file::DataLink;
use pcap_file::pcap::PcapReader;
use pcap_file::pcapng::{Block, PcapNgReader};

use super::CaptureError;

/// What was found in a packet capture.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PcapSummary {
    /// UDP datagrams to the port, passed on.
    pub datagrams: u64,
    /// Packets for other ports or protocols, skipped.
    pub other_packets: u64,
    /// Packets that could not be parsed down to UDP (truncated by the snap length, say), skipped.
    pub malformed_packets: u64,
}

fn slice(link: DataLink, data: &[u8]) -> Option<Result<SlicedPacket<'_>, ()>> {
    let parsed = match link {
        DataLink::ETHERNET => SlicedPacket::from_ethernet(data),
        DataLink::LINUX_SLL => SlicedPacket::from_linux_sll(data),
        DataLink::RAW | DataLink::IPV4 | DataLink::IPV6 => SlicedPacket::from_ip(data),
        _ => return None,
    };
    Some(parsed.map_err(|_| ()))
}

fn handle<E: From<CaptureError>>(
    link: DataLink,
    data: &[u8],
    port: u16,
    summary: &mut PcapSummary,
    f: &mut impl FnMut(&[u8]) -> Result<(), E>,
) -> Result<(), E> {
    match slice(link, data) {
        None => {
            Err(CaptureError::Pcap(format!("link type {link:?} is not supported (Ethernet, Linux SLL or raw IP)"))
                .into())
        }
        Some(Err(())) => {
            summary.malformed_packets += 1;
            Ok(())
        }
        Some(Ok(packet)) => match packet.transport {
            Some(TransportSlice::Udp(udp)) if udp.destination_port() == port => {
                summary.datagrams += 1;
                f(udp.payload())
            }
            _ => {
                summary.other_packets += 1;
                Ok(())
            }
        },
    }
}

/// Call `f` with the payload of every UDP datagram to `port` in a pcap or pcapng stream, in
/// file order. An error from `f` stops the walk and is returned as it is.
pub fn for_each_udp_payload<R: Read, E: From<CaptureError>>(
    mut reader: R,
    port: u16,
    mut f: impl FnMut(&[u8]) -> Result<(), E>,
) -> Result<PcapSummary, E> {
    let mut magic = [0u8; 4];
    reader.read_exact(&mut magic).map_err(|e| CaptureError::Pcap(format!("cannot read the file magic: {e}")))?;
    let stream = Cursor::new(magic).chain(reader);
    let mut summary = PcapSummary::default();
    let err = |e: pcap_file::PcapError| E::from(CaptureError::Pcap(e.to_string()));
    match u32::from_le_bytes(magic) {
        0xA1B2_C3D4 | 0xD4C3_B2A1 | 0xA1B2_3C4D | 0x4D3C_B2A1 => {
            let mut pcap = PcapReader::new(stream).map_err(err)?;
            let link = pcap.header().datalink;
            while let Some(packet) = pcap.next_packet() {
                let packet = packet.map_err(err)?;
                handle(link, &packet.data, port, &mut summary, &mut f)?;
            }
        }
        0x0A0D_0D0A => {
            let mut ng = PcapNgReader::new(stream).map_err(err)?;
            while let Some(block) = ng.next_block() {
                let block = block.map_err(err)?;
                let (interface, data) = match block {
                    Block::EnhancedPacket(p) => (p.interface_id as usize, p.data.into_owned()),
                    Block::SimplePacket(p) => (0, p.data.into_owned()),
                    Block::Packet(p) => (p.interface_id as usize, p.data.into_owned()),
                    _ => continue,
                };
                let link = ng.interfaces().get(interface).map(|i| i.linktype).ok_or_else(|| {
                    CaptureError::Pcap(format!("packet names interface {interface}, which is not described"))
                })?;
                handle(link, &data, port, &mut summary, &mut f)?;
            }
        }
        other => {
            return Err(CaptureError::Pcap(format!(
                "magic 0x{other:08x} is neither pcap nor pcapng (a plain DCA1000 .bin capture is read without --packets)"
            ))
            .into());
        }
    }
    Ok(summary)
}
