<!-- Hard indirect light: a room lit only through a gap. The lamp lies on the floor of
     a small closet behind a partition that stops short of the ceiling; everything the
     camera sees is lit by light that bounced in the closet and came over the top, so
     next-event estimation from the room almost never reaches the lamp. The room is
     dark (albedo 0.25) and a white panel under the closet's ceiling is what shines over
     the top, so most of the light a point in the room receives comes from a narrow
     band of directions. Path guiding's
     test scene (data/scenes/guiding/; measured in the README's guiding tables). -->
<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="res" value="128"/>
    <default name="integrator" value="path"/>
    <integrator type="$integrator"/>
    <sensor type="perspective">
        <float name="fov" value="75"/>
        <transform name="to_world">
            <lookat origin="-1.85, 1.2, 0.9" target="0.6, 0.9, -0.4" up="0, 1, 0"/>
        </transform>
        <sampler type="independent"><integer name="sample_count" value="$spp"/></sampler>
        <film type="hdrfilm">
            <integer name="width" value="$res"/>
            <integer name="height" value="$res"/>
            <rfilter type="box"/>
        </film>
    </sensor>
    <bsdf type="twosided" id="white"><bsdf type="diffuse"><rgb name="reflectance" value="0.25, 0.25, 0.25"/></bsdf></bsdf>
    <bsdf type="twosided" id="red"><bsdf type="diffuse"><rgb name="reflectance" value="0.3, 0.1, 0.08"/></bsdf></bsdf>
    <!-- The room: x in [-2, 2], y in [0, 2], z in [-1, 1]. -->
    <shape type="cube">
        <transform name="to_world"><scale x="2" y="1" z="1"/><translate y="1"/></transform>
        <ref id="white"/>
    </shape>
    <!-- The partition at x = 0.9..1.0, up to y = 1.7 of 2. -->
    <shape type="cube" id="partition">
        <transform name="to_world"><scale x="0.05" y="0.85" z="0.999"/><translate x="0.95" y="0.85"/></transform>
        <ref id="red"/>
    </shape>
    <!-- A white panel under the closet's ceiling: what shines over the partition. -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="0.49" y="0.99"/><rotate x="1" angle="90"/><translate x="1.5" y="1.98"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0.9, 0.9, 0.9"/></bsdf>
    </shape>
    <!-- The lamp on the closet's floor, facing up. -->
    <shape type="rectangle">
        <transform name="to_world">
            <scale x="0.3" y="0.5"/><rotate x="1" angle="-90"/><translate x="1.5" y="0.01"/>
        </transform>
        <bsdf type="diffuse"><rgb name="reflectance" value="0, 0, 0"/></bsdf>
        <emitter type="area"><rgb name="radiance" value="60, 60, 60"/></emitter>
    </shape>
</scene>
